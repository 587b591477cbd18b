"""The names of the parameter presets (classmethods of each model's parameters), in one
place and without importing jax, so that the command line can offer them as choices
before the models load."""

PRESETS = {
    "tendon": ("cat_soleus", "human_patellar", "slides_tendon"),
    "string": ("default", "human_tendon"),
    "mtu": ("cat_soleus",),
}
"""Preset names per model: `TendonParams.<name>()`, `StringParams.<name>()`,
`MTUParams.<name>()`; `"default"` is the class's own defaults (checked against the
classes by the tests)."""
