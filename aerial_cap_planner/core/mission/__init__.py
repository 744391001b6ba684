"""Inspection missions: tours of contact points on several surfaces of one scene (file, order, legs, result)."""
