"""The simulated world (the only layer that imports pybullet): the table, the board, the
letters, the arm, the camera."""
