"""sedlab's own tools: the scaling lab's analysis, the exercise files and the `sedlab` command."""
