"""The vehicle's web page (`rovalloc web`): its own process, a ground station of the daemon."""
