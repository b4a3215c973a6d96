"""QTree, DecisionTree, UPPAAL strategy JSON IO, permissive-strategy trees (see the strategies issue)."""
