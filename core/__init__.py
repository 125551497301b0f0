"""BRDF Slices core: pure numpy, never imports bpy."""
