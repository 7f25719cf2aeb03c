"""Per-robot knowledge, belief/empathy/second-order particles, and the DEL model.

Everything here is computed per robot from that robot's own sensing and the
messages it received — never from the true state.
"""
