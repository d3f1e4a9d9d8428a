"""Agents that fly `multirotor_gym` vehicles: classical model-based baselines
(`multirotor_gym.agents.controllers`) to compare learned policies against."""
