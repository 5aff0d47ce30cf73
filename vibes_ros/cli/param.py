"""``vibes param list|get|set NODE [NAME] [VALUE]``: a node's parameters over the ROS services.

Talks to the standard ``rcl_interfaces`` services every node offers (``/NODE/list_parameters``,
``describe_parameters``, ``get_parameters``, ``set_parameters``), exactly what ``ros2 param``
uses, so both work on the same graph.
"""

HELP = "list, read or change a running node's parameters (the standard parameter services)"

#: Seconds to wait for a node's parameter services.
DEFAULT_TIMEOUT = 5.0


def configure(parser):
    """Add the action, node, name and value arguments."""
    parser.add_argument('action', choices=('list', 'get', 'set'), help='what to do')
    parser.add_argument('node', help='node name, for example vibes_tracker or /ns/vibes_tracker')
    parser.add_argument('name', nargs='?', help='parameter name (get, set)')
    parser.add_argument('value', nargs='?', help='new value as YAML (set), e.g. 0.5, true, [1, 2]')
    parser.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT,
                        help='seconds to wait for the node (default %(default)s)')


def parse_value(text, type_code):
    """Turn YAML ``text`` into a value of the declared parameter type ``type_code``."""
    import yaml
    from rcl_interfaces.msg import ParameterType

    from vibes_ros.cli.main import CommandError
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise CommandError(f'cannot parse value {text!r}: {error}') from error
    converters = {
        ParameterType.PARAMETER_BOOL: bool,
        ParameterType.PARAMETER_INTEGER: int,
        ParameterType.PARAMETER_DOUBLE: float,
        ParameterType.PARAMETER_STRING: str,
    }
    arrays = {
        ParameterType.PARAMETER_BOOL_ARRAY: bool,
        ParameterType.PARAMETER_INTEGER_ARRAY: int,
        ParameterType.PARAMETER_DOUBLE_ARRAY: float,
        ParameterType.PARAMETER_STRING_ARRAY: str,
    }
    if type_code == ParameterType.PARAMETER_STRING:
        return text if not isinstance(value, str) else value
    if type_code in converters:
        convert = converters[type_code]
        if convert is bool and not isinstance(value, bool):
            raise CommandError(f'expected true or false, got {text!r}')
        if convert is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise CommandError(f'expected an integer, got {text!r}')
        if convert is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise CommandError(f'expected a number, got {text!r}')
        return convert(value)
    if type_code in arrays:
        if not isinstance(value, list):
            raise CommandError(f'expected a list such as [1, 2], got {text!r}')
        return [arrays[type_code](item) for item in value]
    return value


def format_value(value):
    """Return a printable form of an rcl_interfaces ParameterValue."""
    from rclpy.parameter import parameter_value_to_python
    python_value = parameter_value_to_python(value)
    return repr(list(python_value) if isinstance(python_value, (tuple, list)) else python_value)


def _describe_range(descriptor):
    """Return ``' [low, high]'`` from a descriptor's range, or ''."""
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        if ranges:
            return f' [{ranges[0].from_value}, {ranges[0].to_value}]'
    return ''


class ParameterClient:
    """Blocking calls to one node's parameter services from a private rclpy node."""

    def __init__(self, ros_node, target, timeout):
        from rcl_interfaces.srv import (
            DescribeParameters, GetParameters, ListParameters, SetParameters)
        self._ros_node = ros_node
        self._timeout = timeout
        base = target if target.startswith('/') else f'/{target}'
        self.target = base
        self._clients = {
            'list': ros_node.create_client(ListParameters, f'{base}/list_parameters'),
            'describe': ros_node.create_client(DescribeParameters, f'{base}/describe_parameters'),
            'get': ros_node.create_client(GetParameters, f'{base}/get_parameters'),
            'set': ros_node.create_client(SetParameters, f'{base}/set_parameters'),
        }

    def call(self, kind, request):
        """Send ``request`` to the ``kind`` service and return the response."""
        import rclpy

        from vibes_ros.cli.main import CommandError
        client = self._clients[kind]
        if not client.wait_for_service(timeout_sec=self._timeout):
            raise CommandError(f'node {self.target} does not answer (no {client.srv_name} '
                               f'within {self._timeout:g} s); is it running in this '
                               f'ROS_DOMAIN_ID?')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self._ros_node, future, timeout_sec=self._timeout)
        if not future.done():
            raise CommandError(f'{client.srv_name} did not reply within {self._timeout:g} s')
        return future.result()

    def names(self):
        """Return the node's parameter names, sorted."""
        from rcl_interfaces.srv import ListParameters
        return sorted(self.call('list', ListParameters.Request()).result.names)

    def describe(self, names):
        """Return the descriptors of ``names``."""
        from rcl_interfaces.srv import DescribeParameters
        return self.call('describe', DescribeParameters.Request(names=names)).descriptors

    def get(self, names):
        """Return the ParameterValues of ``names``."""
        from rcl_interfaces.srv import GetParameters
        return self.call('get', GetParameters.Request(names=names)).values

    def set(self, name, value):
        """Set one parameter; return the SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        parameter = Parameter(name, value=value).to_parameter_msg()
        return self.call('set', SetParameters.Request(parameters=[parameter])).results[0]


def run(args):
    """Run the requested parameter action and print the result."""
    import rclpy

    from vibes_ros.cli.main import CommandError
    if args.action in ('get', 'set') and not args.name:
        raise CommandError(f'vibes param {args.action} needs a parameter NAME')
    if args.action == 'set' and args.value is None:
        raise CommandError('vibes param set needs a VALUE')
    rclpy.init(args=[])
    ros_node = rclpy.create_node('vibes_param_cli', start_parameter_services=False)
    try:
        client = ParameterClient(ros_node, args.node, args.timeout)
        if args.action == 'list':
            return _list(client)
        if args.action == 'get':
            return _get(client, args.name)
        return _set(client, args.name, args.value)
    finally:
        ros_node.destroy_node()
        rclpy.try_shutdown()


def _list(client):
    """Print every parameter with its value, range, live flag and description."""
    names = client.names()
    descriptors = client.describe(names)
    values = client.get(names)
    for name, descriptor, value in zip(names, descriptors, values):
        live = 'read-only' if descriptor.read_only else 'live'
        constraints = descriptor.additional_constraints
        extra = f' {constraints}' if constraints else ''
        print(f'{name} = {format_value(value)}  ({live}{_describe_range(descriptor)}{extra})'
              f'  {descriptor.description}'.rstrip())
    return 0


def _existing(client, name):
    """Return the current ParameterValue of ``name``; CommandError if the node lacks it."""
    from rcl_interfaces.msg import ParameterType

    from vibes_ros.cli.main import CommandError
    values = client.get([name])
    if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
        raise CommandError(f'node {client.target} has no parameter {name!r}')
    return values[0]


def _get(client, name):
    """Print one parameter's value."""
    print(format_value(_existing(client, name)))
    return 0


def _set(client, name, text):
    """Set one parameter to ``text`` converted to its declared type; report the reason if not."""
    from vibes_ros.cli.main import CommandError
    current = _existing(client, name)
    result = client.set(name, parse_value(text, current.type))
    if not result.successful:
        raise CommandError(f'{client.target} rejected {name}={text}: {result.reason}')
    print(f'set {name} = {format_value(client.get([name])[0])}')
    return 0
