"""Report bundles, rubric checks with evidence, feedback pages and the gradebook (README.md)."""
