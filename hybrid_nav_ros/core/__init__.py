"""Pure core: maths and models, no rclpy. One concern per module (see docs/architecture.md)."""
