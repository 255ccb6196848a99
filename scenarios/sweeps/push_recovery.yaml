description: "Push recovery from one steady turning gait (flat_turn at t = 20 s): a 200 N push on the trunk for 0.1-0.25 s (20-50 N s) in 8 world directions, 4 s after it"
from: {scenario: ../flat_turn.yaml, at: 20.0, set: {duration: 21}}
set:
  duration: 24
  events: [{time: 20.0, target: plant, action: push, force: [200, 0, 0], duration: 0.1}]
grid:
  events[0].duration: [0.1, 0.15, 0.2, 0.25]
  events[0].force: [[200, 0, 0], [141.421, 141.421, 0], [0, 200, 0], [-141.421, 141.421, 0], [-200, 0, 0], [-141.421, -141.421, 0], [0, -200, 0], [141.421, -141.421, 0]]
