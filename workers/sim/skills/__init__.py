"""The four basic skills: navigate, grasp, place, move. Each returns an ExecResult."""
