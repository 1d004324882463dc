"""The commands, one module per command: each is one Python call over the stages, with typed
options in and a typed result out, progress through a callback, nothing printed (`cli` prints).
`dubious_sim.pipeline` is their public face."""
