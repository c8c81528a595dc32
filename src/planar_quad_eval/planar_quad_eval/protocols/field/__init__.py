"""The field benchmark through the graph: every trained policy of a Gymnasium task, deployed."""
