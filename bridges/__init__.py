"""Robot-side bridges: processes that own a robot and speak crawld.protocol over zenoh."""
