"""The project's file formats, one module each; :mod:`core.io` reads and writes them by file type.

- :mod:`.exr`: the OpenEXR container (OpenEXR package, with a numpy fallback), atomic writes;
- :mod:`.header`: the header attributes and parsing the project's EXR formats share;
- :mod:`.utia`: UTIA BRDFs, the raw ``.bin`` and the EXR mosaic (docs/utia-format.md);
- :mod:`.measurement_io`: slice measurements, the EXR format and the CSV import
  (docs/measurement-format.md);
- :mod:`.radiance`: Radiance ``.hdr`` environment maps.

The lookup texture's layout lives with its bake in :mod:`core.lut` (docs/shading.md).
"""
