//! # eatc-gridworld (under construction)
