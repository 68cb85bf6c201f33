"""The pinhole camera: intrinsics, what the controller believes of them, the field of view, features drawn in pixels."""
