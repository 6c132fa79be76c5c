"""The MCAP recording choices, named once for the recorder, slime-sim's options and the node's
parameters (no mcap import here, so slime-sim reads its options where mcap is not installed)."""
COMPRESSIONS = ('zstd', 'lz4', 'none')
MIN_CHUNK_BYTES = 1024
CHUNK_BYTES = 1 << 20  # the default: a crash loses at most one chunk of uncompressed messages
