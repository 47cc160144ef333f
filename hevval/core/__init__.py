"""The kernel: runs, channels, units, errors, limits, schemas, atomic outputs, resources, filters.

Every other room may import it; it imports no other room of hevval."""
