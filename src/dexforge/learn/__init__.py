"""Learning: PPO training, evaluation, trajectory collection and datasets (``learn.datasets``)."""
