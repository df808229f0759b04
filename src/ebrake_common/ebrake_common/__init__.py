"""What every ebrake node and tool shares: vehicle parameters, the road friction family, measurements, input checks."""
