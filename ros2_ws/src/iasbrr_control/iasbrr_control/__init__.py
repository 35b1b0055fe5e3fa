"""ORFBLs learning system and IHSMC formation controller."""
