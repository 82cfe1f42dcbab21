hand_add_tool(hinfo)
