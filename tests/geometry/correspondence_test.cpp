// filled in by the mapping work (issue 4)
