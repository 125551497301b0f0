"""Blender shading for tabulated BRDFs (issue 4): the node group, the OSL shader, environment
lights and the canonical preview scene.  Modules here import bpy inside functions only, so
the package (and the CLI) imports without Blender; see docs/shading.md.
"""
