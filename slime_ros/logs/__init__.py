"""The files a run leaves and the tools that read them: MCAP and rerun recording, reading, recovery and replay."""
