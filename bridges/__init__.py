"""Robot-side bridges: processes that own a robot and speak crawld.link.protocol over zenoh."""
