//! # eatc-planner (under construction)
