"""The only package that imports pxr: schema registration, reading stages into records, writing layers."""
