"""System identification as the paper does it (Sections IV-V); see docs/identification.md."""
