"""The run log (SPEC 5, 7.4): MCAP writer and channels, reader, replay, report, scoring."""
