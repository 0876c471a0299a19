"""DexHandDiff-style diffusion planning: joint state-action trajectory diffusion with a learned dynamics
model, two-phase contact-aware guidance, model-written guidance and the Diffuser / Decision Diffuser /
Diffusion Policy baselines. Heavy dependencies (torch, diffusers, gymnasium) are imported in submodules."""
