//! The front's ROS entities: the fully qualified names, types and QoS of its topics and
//! services, the zenoh keys they map to, and the list the liveliness tokens are made from.
use super::{FrontSettings, Naming};
use crate::naming::{self, type_hash, type_name, EntityKind, Qos, TopicInfo};

/// The keys of the front's topics and services.
#[derive(Debug, Clone)]
pub(super) struct Keys {
    pub(super) map: String,
    pub(super) plan: String,
    pub(super) send_goal: String,
    pub(super) get_result: String,
    pub(super) cancel_goal: String,
    pub(super) feedback: String,
    pub(super) status: String,
}

/// Names (fully qualified) and types of the front's entities, with their keys.
pub(super) fn entities(s: &FrontSettings) -> (Keys, Vec<(EntityKind, TopicInfo)>) {
    let ns = naming::normalised_namespace(&s.namespace);
    let action = naming::fully_qualified(&ns, &s.action_name);
    let topic = |name: String, ty: &str, hash: &str, qos: Qos| TopicInfo { name, type_name: ty.to_string(), type_hash: hash.to_string(), qos };
    let map = topic(naming::fully_qualified(&ns, &s.map_topic), type_name::OCCUPANCY_GRID, type_hash::OCCUPANCY_GRID, Qos::MAP);
    let plan = topic(naming::fully_qualified(&ns, &s.plan_topic), type_name::PATH, type_hash::PATH, Qos::PLAN);
    let send_goal = topic(format!("{action}/_action/send_goal"), type_name::COMPUTE_PATH_TO_POSE_SEND_GOAL,
        type_hash::COMPUTE_PATH_TO_POSE_SEND_GOAL, Qos::SERVICES);
    let get_result = topic(format!("{action}/_action/get_result"), type_name::COMPUTE_PATH_TO_POSE_GET_RESULT,
        type_hash::COMPUTE_PATH_TO_POSE_GET_RESULT, Qos::SERVICES);
    let cancel_goal = topic(format!("{action}/_action/cancel_goal"), type_name::CANCEL_GOAL, type_hash::CANCEL_GOAL, Qos::SERVICES);
    let feedback = topic(format!("{action}/_action/feedback"), type_name::COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE,
        type_hash::COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE, Qos::ACTION_FEEDBACK);
    let status = topic(format!("{action}/_action/status"), type_name::GOAL_STATUS_ARRAY, type_hash::GOAL_STATUS_ARRAY, Qos::ACTION_STATUS);
    let key = |t: &TopicInfo| match s.naming {
        Naming::RmwZenoh => naming::data_key(s.domain_id, &t.name, &t.type_name, &t.type_hash),
        Naming::Bridge => naming::bridge_key(&t.name),
    };
    let keys = Keys {
        map: key(&map),
        plan: key(&plan),
        send_goal: key(&send_goal),
        get_result: key(&get_result),
        cancel_goal: key(&cancel_goal),
        feedback: key(&feedback),
        status: key(&status),
    };
    let list = vec![
        (EntityKind::Subscription, map),
        (EntityKind::Publisher, plan),
        (EntityKind::Service, send_goal),
        (EntityKind::Service, get_result),
        (EntityKind::Service, cancel_goal),
        (EntityKind::Publisher, feedback),
        (EntityKind::Publisher, status),
    ];
    (keys, list)
}

/// The ROS key of each of the front's topics and services, for clients and tests.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosKeys {
    /// `/map`.
    pub map: String,
    /// `/plan`.
    pub plan: String,
    /// The action's goal service.
    pub send_goal: String,
    /// The action's result service.
    pub get_result: String,
    /// The action's cancel service.
    pub cancel_goal: String,
    /// The action's feedback topic.
    pub feedback: String,
    /// The action's status topic.
    pub status: String,
}

/// The keys the front with `settings` uses.
pub fn ros_keys(settings: &FrontSettings) -> RosKeys {
    let (k, _) = entities(settings);
    RosKeys { map: k.map, plan: k.plan, send_goal: k.send_goal, get_result: k.get_result, cancel_goal: k.cancel_goal, feedback: k.feedback, status: k.status }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridge_keys_are_plain_names() {
        let s = FrontSettings { naming: Naming::Bridge, domain_id: 7, ..FrontSettings::default() };
        let k = ros_keys(&s);
        assert_eq!(k.map, "map");
        assert_eq!(k.plan, "plan");
        assert_eq!(k.send_goal, "compute_path_to_pose/_action/send_goal");
        assert_eq!(k.get_result, "compute_path_to_pose/_action/get_result");
        assert_eq!(k.cancel_goal, "compute_path_to_pose/_action/cancel_goal");
        assert_eq!(k.feedback, "compute_path_to_pose/_action/feedback");
        assert_eq!(k.status, "compute_path_to_pose/_action/status");
        let s = FrontSettings { naming: Naming::Bridge, namespace: "/robot1/".into(), ..FrontSettings::default() };
        let k = ros_keys(&s);
        assert_eq!(k.map, "robot1/map");
        assert_eq!(k.send_goal, "robot1/compute_path_to_pose/_action/send_goal");
        // An absolute topic name ignores the namespace, as in ROS.
        let s = FrontSettings { naming: Naming::Bridge, namespace: "robot1".into(), map_topic: "/map".into(), ..FrontSettings::default() };
        assert_eq!(ros_keys(&s).map, "map");
    }

    #[test]
    fn rmw_zenoh_keys_are_unchanged() {
        let k = ros_keys(&FrontSettings::default());
        assert_eq!(k.map, "0/map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7");
    }
}
