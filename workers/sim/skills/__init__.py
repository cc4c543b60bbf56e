"""The basic skills (navigate, grasp, place, move), each with its argument parsing, by name in
`registry`. Each returns an ExecResult."""
