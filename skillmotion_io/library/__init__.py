"""Library stores: thousands of assets in one Zarr store with an index."""
