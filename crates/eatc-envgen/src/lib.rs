//! # eatc-envgen (under construction)
