"""RL agents (stable-baselines3 PPO and SAC) on the cage-design environments.

- `agents`: training, the policy folder format, loading;
- `evaluate`: running a policy for a budget of evaluations on held-out conditions, and the
  scores (best scalar objective, hypervolume) shared with the benchmark;
- `benchmark`: policies against random, TPE and NSGA-II search at equal simulator budgets;
- `cli`: ``cage-env rl train | evaluate | benchmark``.
"""
