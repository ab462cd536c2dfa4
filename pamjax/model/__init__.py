"""The model chain: scenario, plant, controller, rollout, cost, metrics, gradients (pure JAX)."""
