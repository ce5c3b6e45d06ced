//! # eatc-arm (under construction)
