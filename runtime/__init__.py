"""Runtime."""

