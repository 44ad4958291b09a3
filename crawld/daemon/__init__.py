"""The daemon: the fixed-rate loop that owns time (loop, rt), the controller that turns a sample
into a command through the core, the commands it takes over zenoh, and systemd notification."""
