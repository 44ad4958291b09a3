"""NAOqi robots (NAO V4-V6 through libqi), with the virtual NAOqi service that stands in for one."""
