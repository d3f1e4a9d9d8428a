"""Agents that fly `multirotor_gym` vehicles: classical model-based baselines
(`agents.controllers`) to compare learned policies against."""
