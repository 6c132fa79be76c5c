"""slime-batch: many runs of the offline runner (a sweep or a data set of scenes) on Dask, each job written atomically."""
