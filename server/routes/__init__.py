"""HTTP routes, kept thin: each hands its work to the lab's parts."""
