"""Graded tests, one module per exercise. Each test compares the submission with ddpg_ref on small seeded inputs."""
