"""gym_eval: a user's policy for any Gymnasium env through the graph under the deployment conditions."""
