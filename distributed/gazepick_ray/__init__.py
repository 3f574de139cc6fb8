"""Run gazepick's shards (generate, dataset, eval identify) as Ray tasks and merge them."""
