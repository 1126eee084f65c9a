"""The replay debugger's simulating half: exact re-simulation, a policy against the recorded observations, and
branching a policy off a recorded state (``reel debug``). The stepper, which only reads, is ``replay.debugger``."""
