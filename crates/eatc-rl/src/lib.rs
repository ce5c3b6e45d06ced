//! # eatc-rl (under construction)
