//! # eatc-pusher (under construction)
