"""slime-batch: many runs of the offline runner (a sweep or a data set of scenes) on Dask, each job written atomically."""

MAX_JOBS = 10_000  # slime-batch --max-jobs: a spec making more is refused before any job is built
