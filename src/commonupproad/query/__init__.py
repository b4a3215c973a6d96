"""UPPAAL query language parser -> engine calls (see the UPPAAL interop issue)."""
