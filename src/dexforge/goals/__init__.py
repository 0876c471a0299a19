"""CoDex goal side: semantic grounding (``grounding``) and goal-pose search (``cem``: VLM-CEM and the PIVOT
baselines), with the offline responders of their prompts (``responders``)."""
