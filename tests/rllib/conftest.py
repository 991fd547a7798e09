"""Every Ray instance these tests start is private and stays on the loopback address."""

from agents.training.rllib import loopback_if_local

loopback_if_local(None)
