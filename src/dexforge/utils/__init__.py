"""Small shared helpers (atomic io, quaternions)."""
