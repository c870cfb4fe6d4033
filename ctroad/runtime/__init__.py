"""The node runtime: bus, nodes, clocks, launch files, launcher, introspection.

See docs/runtime.md. Modules are imported on demand (``ctroad.runtime.node`` etc.), so
that importing this package costs nothing.
"""
