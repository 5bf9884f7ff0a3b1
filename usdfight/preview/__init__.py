"""Preview rendering with pyvista and image writing with OpenImageIO."""
