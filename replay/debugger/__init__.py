"""``reel debug --step``: the terminal stepper, which only reads; the simulating half is ``control.debugger``."""
