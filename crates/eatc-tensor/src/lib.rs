//! # eatc-tensor (under construction)
