"""Virtual linkages (paper §3): the kernel of the interaction matrix, its class and name, the canonical tasks."""
